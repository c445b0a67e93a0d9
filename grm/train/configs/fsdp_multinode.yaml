# On every node (machine_rank 0 on the node at main_process_ip, 1 on the other), the same command:
# accelerate launch --config_file grm/train/configs/fsdp_multinode.yaml --machine_rank R --main_process_ip IP \
#   -m grm train vlm --corpus s3://bucket/corpus --run /shared/runs/vlm --model M --no-lora --bf16
# Two nodes with 8 GPUs each: num_processes counts all 16. HYBRID_SHARD shards the model within a node and
# replicates it across nodes, so only gradients cross the network; use FULL_SHARD if one node cannot hold it.
compute_environment: LOCAL_MACHINE
distributed_type: FSDP
mixed_precision: bf16
num_machines: 2
num_processes: 16
machine_rank: 0
main_process_ip: 10.0.0.1  # placeholder: the machine_rank 0 node's address (or --main_process_ip)
main_process_port: 29500
rdzv_backend: static
same_network: true
fsdp_config:
  fsdp_version: 1
  fsdp_auto_wrap_policy: TRANSFORMER_BASED_WRAP
  fsdp_transformer_layer_cls_to_wrap: Qwen2_5_VLDecoderLayer,Qwen2_5_VLVisionBlock
  fsdp_sharding_strategy: HYBRID_SHARD
  fsdp_backward_prefetch: BACKWARD_PRE
  fsdp_state_dict_type: FULL_STATE_DICT
  fsdp_offload_params: false
  fsdp_use_orig_params: true
  fsdp_sync_module_states: true
  fsdp_cpu_ram_efficient_loading: true
