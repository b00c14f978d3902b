# One machine: penumbrad in a container, its volume store in a named volume.
#
#   deploy/base-image.sh                               # once, where no registry is reachable
#   podman-compose -f deploy/compose.yaml up -d        # or: docker compose -f ... up -d
#
# The port is published on loopback only: put a TLS-terminating proxy in front (or set
# PENUMBRA_TOKEN and publish on all interfaces) before other machines reach it.
name: penumbra
services:
  penumbra:
    build:
      context: ..
      dockerfile: deploy/Containerfile
      args:
        # Where a registry is reachable: BASE: debian:bookworm-slim
        BASE: localhost/penumbra-base:bookworm
    image: localhost/penumbra:latest
    restart: unless-stopped
    ports:
      - "127.0.0.1:8080:8080"
    environment:
      PENUMBRA_ADDRESS: "0.0.0.0"
      PENUMBRA_PORT: "8080"
      PENUMBRA_DATA_DIR: /var/lib/penumbra
      PENUMBRA_HOST_CACHE_MIB: "2048"
      PENUMBRA_DEVICE_BUDGET_MIB: "4096"
      PENUMBRA_QUEUE_LENGTH: "32"
      PENUMBRA_DEADLINE_MS: "30000"
      # PENUMBRA_TOKEN: change-me            # clients then send Authorization: Bearer ...
      # PENUMBRA_CORS_ORIGINS: https://viewer.example.com
    volumes:
      - penumbra-data:/var/lib/penumbra
    # The image's HEALTHCHECK, spelt out for compose (and for images built in OCI format).
    healthcheck:
      test: ["CMD", "/bin/bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /healthz HTTP/1.0\\r\\n\\r\\n' >&3 && head -n 1 <&3 | grep -q ' 200 '"]
      interval: 15s
      timeout: 5s
      retries: 3
      start_period: 20s
    stop_signal: SIGTERM
    stop_grace_period: 45s
    ulimits:
      nofile: {soft: 1024, hard: 1024}
      nproc: {soft: 1024, hard: 1024}
    # NVIDIA GPUs (NVIDIA container toolkit; the image from deploy/Containerfile.nvidia):
    # image: localhost/penumbra:nvidia
    # deploy:
    #   resources:
    #     reservations:
    #       devices:
    #         - driver: nvidia
    #           count: 1
    #           capabilities: [gpu, graphics, compute, utility]
volumes:
  penumbra-data: {}
