"""f_semantic: goal segmentation for the phase switch and the exploit module.

Modules: `interface` (the `Segmenter` protocol), `labels` (render ids <-> network classes),
`segmenter` (the ground-truth pass-through and the learned segmenter), `calibration` (its
probabilities' temperature and class biases), `model` (a RedNet-like RGB-D encoder-decoder),
`scores` (IoU, confusion, a segmenter's scores on frames) and `external` (the plug-in point for
an external detector). It never imports a simulator: the labelled frames are rendered by
`xgx.envs.objectnav.frames`, training is `xgx.train.segmenter` (calibration
`xgx.train.segmenter_calibration`), evaluation `xgx.eval.segmenter`, and the last-mile agent
with a learned segmenter is `xgx.agents.composite.exploit_lastmile_learned`.
"""
