# The scaled-out service: `docker compose -f docker/compose.scale.yaml up --scale fit-worker=4`
# from the repository root.
# - postgres: the metadata and the job queue (leases, FOR UPDATE SKIP LOCKED).
# - api: the HTTP service with no fit worker inside it (--workers 0); it renders
#   previews itself and streams the progress of fits that run in the workers.
# - fit-worker: `specula-server worker`, as many as --scale says; kill one and its job's
#   lease runs out (--lease-s, 30 s) and another worker takes it.
# Blobs (measurement bytes) are files in the shared `specula-data` volume, so every
# service runs on one host; an object-store blob backend is not built yet.
# Create a team and a token before clients connect:
#   docker compose -f docker/compose.scale.yaml run --rm api admin create-team studio
x-specula: &specula
  build:
    context: ..
    dockerfile: docker/Dockerfile
  volumes:
    - specula-data:/data
  environment:
    SPECULA_DATABASE_URL: postgres://specula:specula@postgres:5432/specula
  depends_on:
    postgres:
      condition: service_healthy
  restart: unless-stopped
services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: specula
      POSTGRES_PASSWORD: specula
      POSTGRES_DB: specula
    volumes:
      - specula-pg:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U specula"]
      interval: 2s
      retries: 30
    restart: unless-stopped
  api:
    <<: *specula
    command: ["--workers", "0"]
    ports:
      - "8080:8080"
  fit-worker:
    <<: *specula
    # After the API server, which waits for PostgreSQL (migrations take an advisory lock,
    # so concurrent starts are safe anyway).
    depends_on:
      - api
    command: ["worker", "--concurrency", "1"]
volumes:
  specula-data:
  specula-pg:
