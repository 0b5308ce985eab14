# Multi-stage image of the Specula server. Build from the repository root:
#   docker build -f docker/Dockerfile -t specula .
# The build step is the README's: `cargo build --release --locked -p specula-server -p specula-client`
# (what ./scripts/run.sh runs). The test command builds the same sources once, in the test
# profile, and smoke-runs those binaries; it no longer compiles everything again in release.
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p specula-server -p specula-client

FROM debian:bookworm-slim
# mesa-vulkan-drivers: lavapipe, so that previews render without a GPU.
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates mesa-vulkan-drivers \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/specula-server /src/target/release/specula /usr/local/bin/
VOLUME /data
EXPOSE 8080
# Beyond loopback the server needs a team (see README): create one with
#   docker compose run --rm specula specula-server --data-dir /data admin create-team studio
ENTRYPOINT ["specula-server", "--bind", "0.0.0.0:8080", "--data-dir", "/data"]
