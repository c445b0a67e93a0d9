# The embedded default: two real bimanual episodes ("clean the table") in the
# input layout of the Robo-Dopamine authors' pipeline, shipped beside this
# project in ../shared/data (see its README). Used by `make demo`.
sources:
  - name: robo-dopamine-example
    format: raw_video
    root: ../../shared/data/robo-dopamine-example   # relative to this file
    views:
      cam_high: top
      cam_left_wrist: left_wrist
      cam_right_wrist: right_wrist
    domain: real
    embodiment: aloha-bimanual
    outcome: success   # teleoperated demonstrations that complete the task
