# The robot's deployment config, mounted read-only at /config/robot.yaml in every container.
# Real models from the read-only /models volume (deploy/fetch-models fills it).
robot_id: robot
zenoh:
  mode: client
  connect: [tcp/127.0.0.1:7447]
log:
  format: json
camera:
  source: live
  devices: { left: /dev/video0, front: /dev/video2, right: /dev/video4 }
perception:
  encoder: siglip
  encoder_model: { path: /models/siglip-base-patch16-224, dtype: float16, device: cuda }
  segmentation: segformer
  segmentation_model: { path: /models/segformer-b0-finetuned-ade-512-512, dtype: float16, device: cuda }
  ocr: doctr
  ocr_model: { path: /models/doctr, device: cuda }
reasoner:
  backend: gemma3
  model: { path: /models/gemma-3-4b-it, dtype: bfloat16, device: cuda }
matcher:
  text_model: { path: /models/all-MiniLM-L6-v2, device: cpu }
executor:
  driver: serial
  required_services: [camera, perception, matcher]
