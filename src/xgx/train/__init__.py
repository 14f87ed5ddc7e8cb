"""The training commands: `minigrid` (PPO / XGX on MiniGrid), `demos` (expert demonstrations),
`il` (behaviour cloning of the explorer), `rl` (ObjectNav RL fine-tuning, PPO / XGX, DD-PPO) and
`segmenter` (the RGB-D goal segmenter). Each exposes `main(argv)` for `xgx.cli`."""
