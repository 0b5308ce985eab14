# The scaled-out service: `docker compose -f docker/compose.scale.yaml up --scale fit-worker=4`
# from the repository root.
# - postgres: the metadata and the job queue (leases, FOR UPDATE SKIP LOCKED).
# - minio: the S3-compatible blob store (measurement bytes and the render cache), with
#   `minio-init` creating its bucket once. The services share no volume: each one's
#   data directory only stages uploads.
# - api: the HTTP service with no fit worker inside it (--workers 0); it renders
#   previews itself, caches them in the bucket, and streams the progress of fits that
#   run in the workers.
# - fit-worker: `specula-server worker`, as many as --scale says, on any host that
#   reaches postgres and minio; kill one and its job's lease runs out (--lease-s, 30 s)
#   and another worker takes it.
# - render-worker: `specula-server worker --role render`, for a GPU host: while one is
#   alive, the API server queues its previews for it and serves the PNGs it puts in the
#   bucket; with none, the API server draws them itself (on its CPU when it has no GPU).
#   Uncomment its device reservation on a host with the NVIDIA Container Toolkit, or
#   `--scale render-worker=0` to draw on the API server.
# Change the placeholder credentials below before exposing anything. Create a team and
# a token before clients connect:
#   docker compose -f docker/compose.scale.yaml run --rm api admin create-team studio
x-specula: &specula
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment:
    SPECULA_DATABASE_URL: postgres://specula:specula@postgres:5432/specula
    SPECULA_BLOB_URL: s3://specula/library
    AWS_ENDPOINT_URL: http://minio:9000
    AWS_ACCESS_KEY_ID: specula
    AWS_SECRET_ACCESS_KEY: specula-secret
    AWS_REGION: us-east-1
  depends_on:
    postgres:
      condition: service_healthy
    minio-init:
      condition: service_completed_successfully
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
  minio:
    image: minio/minio
    command: ["server", "/data"]
    environment:
      MINIO_ROOT_USER: specula
      MINIO_ROOT_PASSWORD: specula-secret
    volumes:
      - specula-blobs:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 2s
      retries: 30
    restart: unless-stopped
  minio-init:
    image: minio/mc
    depends_on:
      minio:
        condition: service_healthy
    entrypoint:
      - sh
      - -c
      - mc alias set local http://minio:9000 specula specula-secret && mc mb --ignore-existing local/specula
  api:
    <<: *specula
    command: ["--workers", "0"]
    ports:
      - "8080:8080"
  fit-worker:
    <<: *specula
    # After the API server, which runs the migrations (they take an advisory lock, so
    # concurrent starts are safe anyway).
    depends_on:
      api:
        condition: service_started
    command: ["worker", "--concurrency", "1"]
  render-worker:
    <<: *specula
    depends_on:
      api:
        condition: service_started
    command: ["worker", "--role", "render"]
    # On a GPU host, the renders run on its device (NVIDIA Container Toolkit):
    # deploy:
    #   resources:
    #     reservations:
    #       devices:
    #         - driver: nvidia
    #           count: 1
    #           capabilities: [gpu, graphics]
volumes:
  specula-pg:
  specula-blobs:
