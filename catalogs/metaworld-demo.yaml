# The embedded default corpus: Metaworld episodes generated on the spot (a few
# minutes on 2 cores the first time, cached afterwards). Scripted-expert,
# partial and failed rollouts of four tasks, three cameras at 96 px, with the
# simulator's outcome and ground-truth sub-task keyframes. Used by `make demo`.
# A larger share of val/test episodes than the default keeps a few held out
# for evaluation in a corpus this small.
splits: {val: 0.15, test: 0.15}
sources:
  - name: metaworld-demo
    format: lerobot
    root: ../corpora/sources/metaworld-demo   # relative to this file; generated when missing
    generate:
      metaworld:
        tasks: [pick-place-v3, drawer-open-v3, push-v3, button-press-topdown-v3]
        episodes_per_task: 12                 # 6 expert, 3 partial, 3 failure
        cameras: [corner, topview, gripperPOV]  # stored as views front, top, wrist
        size: 96
        seed: 0
        modes: [expert, expert, partial, failure]
    domain: sim
    embodiment: sawyer
    gripper_key: observation.state[3]       # how far apart the fingers are (keyframe proposals read it)
    ee_position_key: observation.state[0:3]  # the hand position
