# `docker compose -f docker/compose.yaml up` from the repository root: the server and
# its data volume. Create a team and a token before clients connect (README).
services:
  specula:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "8080:8080"
    volumes:
      - specula-data:/data
    restart: unless-stopped
volumes:
  specula-data:
