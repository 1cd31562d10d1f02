# One server and one simulated robot on a private network (podman compose / docker compose).
#   podman compose -f deploy/compose.yaml up --build
# The server listens in plaintext on the compose network (--allow-insecure-remote, the image's default
# arguments) and is published on the host's loopback only. For TLS and API keys see deploy/k8s.
services:
  server:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: sparseplan:latest
    ports:
      - "127.0.0.1:50051:50051"
      - "127.0.0.1:8080:8080"
      - "127.0.0.1:9464:9464"
    healthcheck:
      test: ["CMD", "sparseplan", "--target", "127.0.0.1:50051", "health"]
      interval: 2s
      retries: 60
    stop_grace_period: 30s
  robot:
    image: sparseplan:latest
    depends_on:
      server:
        condition: service_healthy
    entrypoint: ["sparseplan-robot"]
    command: ["--target", "server:50051", "--env", "pointmaze", "--episodes", "3", "--steps", "100"]
