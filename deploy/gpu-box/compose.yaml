# Multi-machine variant, GPU box side: a router and the reasoner (desktop CUDA base image).
# The robot's router connects here (deploy/compose.remote-reasoner.yaml). Open TCP 7447 to
# the robot only; see "Deploy on the robot" in the README for authentication.
#   docker compose -f deploy/gpu-box/compose.yaml up -d
services:
  router:
    build: { context: ../.., dockerfile: deploy/docker/Dockerfile.router }
    image: iros/router:latest
    restart: unless-stopped
    network_mode: host
    mem_limit: 128m
    healthcheck:
      test: ["CMD-SHELL", "bash -c '</dev/tcp/127.0.0.1/7447' || exit 1"]
      interval: 5s
      timeout: 2s
      retries: 5
  reasoner:
    build:
      context: ../..
      dockerfile: deploy/docker/Dockerfile.torch
      args: { SERVICE: reasoner, BASE_IMAGE: "pytorch/pytorch:2.5.1-cuda12.4-cudnn9-runtime" }
    image: iros/reasoner:desktop
    restart: unless-stopped
    network_mode: host
    runtime: nvidia
    mem_limit: 24g
    environment: { IROS_CONFIG: /config/robot.yaml, HF_HUB_OFFLINE: "1" }
    volumes:
      - ../config/robot.yaml:/config/robot.yaml:ro
      - ${IROS_MODELS:-/opt/iros/models}:/models:ro
    depends_on:
      router: { condition: service_healthy }
    healthcheck:
      test: ["CMD", "iros", "health", "--service", "reasoner", "--timeout", "2"]
      interval: 5s
      timeout: 4s
      retries: 3
      start_period: 300s
