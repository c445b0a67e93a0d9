# LIBERO (all four suites), LeRobot v3.0 port (hub id HuggingFaceVLA/libero).
#   grm ingest --catalog catalogs/libero.yaml --root libero=/data/libero --corpus CORPUS
# `image` is the third-person agent view, `image2` the wrist camera. Every
# episode is a successful human demonstration; LIBERO carries no success flag.
sources:
  - name: libero
    format: lerobot
    root: ~/.cache/huggingface/lerobot/HuggingFaceVLA/libero
    views:
      observation.images.image: front
      observation.images.image2: wrist
    domain: sim
    embodiment: franka-panda
    outcome: success
