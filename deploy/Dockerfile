# sparseplan-server image: built from Debian bookworm packages only, serving the embedded default models.
#
#   podman build -f deploy/Dockerfile -t sparseplan:latest .        (or docker build; context: the repo root)
#   podman run --rm -p 127.0.0.1:50051:50051 -p 127.0.0.1:9464:9464 sparseplan:latest
#
# Without a registry, make the base image first: bash deploy/make_base_image.sh (see deploy/README.md).
# The image is portable (no -march=native); the trainer, tests and benchmarks are not built.
ARG BASE=debian:bookworm

FROM ${BASE} AS build
ARG DEBIAN_FRONTEND=noninteractive
RUN apt-get update -q && apt-get install -y -q --no-install-recommends \
      build-essential cmake ninja-build pkg-config ca-certificates \
      libeigen3-dev nlohmann-json3-dev libabsl-dev \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libssl-dev libcurl4-openssl-dev \
      libcpp-httplib-dev prometheus-cpp-dev grpc-proto \
      libopencv-dev libmujoco-dev libqhull-dev libosmesa6-dev libgl-dev \
      libcli11-dev libspdlog-dev \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY CMakeLists.txt CMakePresets.json ./
COPY core/ core/
COPY proto/ proto/
COPY server/ server/
COPY client/ client/
COPY loadtest/ loadtest/
COPY sim/ sim/
COPY tools/ tools/
COPY models/ models/
RUN cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSPARSEPLAN_NATIVE=OFF \
      -DSPARSEPLAN_BUILD_TESTS=OFF -DSPARSEPLAN_BUILD_BENCH=OFF -DSPARSEPLAN_BUILD_TRAINER=OFF \
    && cmake --build build --target sparseplan-server sparseplan-robot sparseplan-loadgen sparseplan
# The Debian packages that own the shared libraries the binaries link: the runtime stage installs
# exactly these.
RUN for b in build/server/sparseplan-server build/client/sparseplan-robot build/client/sparseplan \
             build/loadtest/sparseplan-loadgen; do ldd "$b"; done \
    | awk '$3 ~ /^\// {print $3}' | sort -u \
    | while read -r lib; do p="$(realpath "$lib")"; dpkg -S "$p" 2>/dev/null || dpkg -S "${p#/usr}"; done \
    | cut -d: -f1 | sort -u > /runtime-packages \
    && cat /runtime-packages

FROM ${BASE}
ARG DEBIAN_FRONTEND=noninteractive
COPY --from=build /runtime-packages /runtime-packages
RUN apt-get update -q && apt-get install -y -q --no-install-recommends $(cat /runtime-packages) ca-certificates \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/server/sparseplan-server /src/build/client/sparseplan-robot \
                  /src/build/client/sparseplan /src/build/loadtest/sparseplan-loadgen /usr/local/bin/
# The embedded default models and the simulator's MJCF assets are looked up where they were built from.
COPY --from=build /src/models /src/models
COPY --from=build /src/sim/assets /src/sim/assets
COPY deploy/config/server.json /etc/sparseplan/server.json
# OSMesa (the simulated robot's renderer) would try to create a shader cache in $HOME.
ENV MESA_SHADER_CACHE_DISABLE=true
USER 65532:65532
EXPOSE 50051 8080 9464
# Plaintext on the pod network only with the explicit flag; deploy/k8s mounts TLS and keys instead.
ENTRYPOINT ["sparseplan-server", "--config", "/etc/sparseplan/server.json"]
CMD ["--allow-insecure-remote"]
