"""f_semantic: goal segmentation for the phase switch and the exploit module.

Modules: `labels` (render ids <-> network classes), `segmenter` (the `Segmenter` interface, the
ground-truth pass-through, the learned segmenter), `model` (a RedNet-like RGB-D encoder-decoder),
`frames` (labelled frames rendered in ObjectNav houses), `train` (`xgx segmenter train`),
`evaluate` (`xgx segmenter eval`), `external` (the plug-in point for an external detector) and
`lastmile` (the last-mile agent with a learned segmenter). The core never imports a simulator:
only `frames`, `evaluate` and `lastmile` touch the ObjectNav task.
"""
