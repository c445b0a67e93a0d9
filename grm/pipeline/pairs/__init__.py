"""`grm pairs`: stratified hop/gap pair sampling with zero-hop anchors and recorded augmentations."""
