"""Looking at episodes: `draw` (top-down maps, depth colouring, frame stacks: the pictures both
commands share), `episode` (`xgx objectnav view`: a dataset episode, or an agent's, rendered) and
`replay` (`xgx objectnav replay`: an evaluated episode from its record and trace)."""
