"""The VLM GRM: any Qwen2.5-VL-architecture checkpoint fine-tuned to answer <score>+NN%</score>."""
