# DROID 1.0.1, LeRobot v3.0 port (hub id lerobot/droid_1.0.1). Download it
# yourself (grm never reaches the Hub), then point at it:
#   grm ingest --catalog catalogs/droid.yaml --root droid=/data/droid_1.0.1 --corpus CORPUS
# Three cameras per episode; each episode carries up to three language
# annotations (the first non-empty is canonical, the others paraphrases) and a
# per-frame `is_episode_successful` flag. Episodes without any instruction are
# quarantined ("no task text").
sources:
  - name: droid
    format: lerobot
    root: ~/.cache/huggingface/lerobot/lerobot/droid_1.0.1
    views:
      observation.images.exterior_1_left: side_left
      observation.images.exterior_2_left: side_right
      observation.images.wrist_left: wrist
    task_keys: [language_instruction, language_instruction_2, language_instruction_3]
    success_key: is_episode_successful
    domain: real
    embodiment: franka-panda
