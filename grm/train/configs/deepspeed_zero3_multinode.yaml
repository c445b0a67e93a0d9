# On every node (machine_rank 0 on the node at main_process_ip, 1 on the other), the same command:
# accelerate launch --config_file grm/train/configs/deepspeed_zero3_multinode.yaml --machine_rank R --main_process_ip IP \
#   -m grm train vlm --corpus s3://bucket/corpus --run /shared/runs/vlm --model M --no-lora --bf16
# Two nodes with 8 GPUs each: num_processes counts all 16. The standard launcher runs torchrun on each node
# (no ssh, no hostfile). Needs `pip install deepspeed` on every node.
compute_environment: LOCAL_MACHINE
distributed_type: DEEPSPEED
mixed_precision: bf16
num_machines: 2
num_processes: 16
machine_rank: 0
main_process_ip: 10.0.0.1  # placeholder: the machine_rank 0 node's address (or --main_process_ip)
main_process_port: 29500
rdzv_backend: static
same_network: true
deepspeed_config:
  deepspeed_multinode_launcher: standard
  zero_stage: 3
  zero3_init_flag: true
  zero3_save_16bit_model: true
  offload_optimizer_device: none
  offload_param_device: none
  gradient_accumulation_steps: 1
  gradient_clipping: 1.0
