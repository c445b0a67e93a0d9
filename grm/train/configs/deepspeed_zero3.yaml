# accelerate launch --config_file grm/train/configs/deepspeed_zero3.yaml -m grm train vlm --corpus C --run R --model M --no-lora --bf16
# One node with 8 GPUs; for several nodes see deepspeed_zero3_multinode.yaml and docs/training.md.
# Needs `pip install deepspeed`.
compute_environment: LOCAL_MACHINE
distributed_type: DEEPSPEED
mixed_precision: bf16
num_machines: 1
num_processes: 8
machine_rank: 0
main_process_ip: null
main_process_port: 29500
rdzv_backend: static
same_network: true
deepspeed_config:
  zero_stage: 3
  zero3_init_flag: true
  zero3_save_16bit_model: true
  offload_optimizer_device: none
  offload_param_device: none
  gradient_accumulation_steps: 1
  gradient_clipping: 1.0
