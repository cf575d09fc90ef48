# Development machine override (x86 + CUDA GPU, or CPU only): the simulator instead of
# cameras, desktop PyTorch base, no serial port.
#   docker compose -f deploy/compose.yaml -f deploy/compose.dev.yaml up
services:
  camera:
    devices: !reset []
    environment:
      IROS__CAMERA__SOURCE: sim
  perception:
    build:
      args: { BASE_IMAGE: "pytorch/pytorch:2.5.1-cuda12.4-cudnn9-runtime" }
  reasoner:
    build:
      args: { BASE_IMAGE: "pytorch/pytorch:2.5.1-cuda12.4-cudnn9-runtime" }
  executor:
    devices: !reset []
    environment:
      IROS__EXECUTOR__DRIVER: sim
