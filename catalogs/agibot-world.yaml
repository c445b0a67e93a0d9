# AgiBot World, LeRobot port (head + two hand cameras, tasks in meta/tasks).
# The public port is LeRobot v2.1: convert it to v3.0 first with
#   python -m lerobot.datasets.v30.convert_dataset_v21_to_v30 --repo-id ... --root ...
# then
#   grm ingest --catalog catalogs/agibot-world.yaml --root agibot-world=/data/agibot_world --corpus CORPUS
sources:
  - name: agibot-world
    format: lerobot
    root: ~/.cache/huggingface/lerobot/agibot-world/AgiBotWorld-Beta
    views:
      observation.images.head: top
      observation.images.hand_left: left_wrist
      observation.images.hand_right: right_wrist
    domain: real
    embodiment: agibot-g1
    outcome: success
