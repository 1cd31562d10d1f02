# sparseplan-server image: built from Debian bookworm packages only, serving the embedded default models.
#
#   podman build -f deploy/Dockerfile -t sparseplan:latest .        (or docker build; context: the repo root)
#   podman run --rm -p 127.0.0.1:50051:50051 -p 127.0.0.1:9464:9464 sparseplan:latest
#
# Without a registry, make the base image first: bash deploy/make_base_image.sh (see deploy/README.md).
# The image is portable (no -march=native); the trainer, tests and benchmarks are not built. The runtime
# stage installs the build's .deb (cpack), so it holds what `cmake --install` installs, under /usr.
ARG BASE=debian:bookworm

FROM ${BASE} AS build
ARG DEBIAN_FRONTEND=noninteractive
# What --version prints after the project version (the context has no .git):
#   --build-arg SPARSEPLAN_GIT_DESCRIBE="$(git describe --always --dirty --tags)"
ARG SPARSEPLAN_GIT_DESCRIBE=
RUN apt-get update -q && apt-get install -y -q --no-install-recommends \
      build-essential cmake ninja-build pkg-config ca-certificates dpkg-dev file \
      libeigen3-dev nlohmann-json3-dev libabsl-dev \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libssl-dev libcurl4-openssl-dev \
      libcpp-httplib-dev prometheus-cpp-dev grpc-proto \
      libopencv-dev libmujoco-dev libqhull-dev libosmesa6-dev libgl-dev \
      libcli11-dev libspdlog-dev \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY CMakeLists.txt CMakePresets.json ./
COPY cmake/ cmake/
COPY core/ core/
COPY cli/ cli/
COPY proto/ proto/
COPY server/ server/
COPY client/ client/
COPY loadtest/ loadtest/
COPY sim/ sim/
COPY tools/ tools/
COPY models/ models/
RUN cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSPARSEPLAN_NATIVE=OFF \
      -DSPARSEPLAN_BUILD_TESTS=OFF -DSPARSEPLAN_BUILD_BENCH=OFF -DSPARSEPLAN_BUILD_TRAINER=OFF \
      -DSPARSEPLAN_GIT_DESCRIBE="${SPARSEPLAN_GIT_DESCRIBE}" \
    && cmake --build build
# The Debian package of the install tree (cmake/SparseplanPackaging.cmake): the programs in /usr/bin, the
# default models and sim assets in /usr/share/sparseplan (where the programs look for them), and a Depends
# field that dpkg-shlibdeps derived from the libraries the programs link.
RUN cd build && cpack -G DEB && mv sparseplan_*.deb /sparseplan.deb \
    && dpkg-deb -f /sparseplan.deb Depends

FROM ${BASE}
ARG DEBIAN_FRONTEND=noninteractive
COPY --from=build /sparseplan.deb /tmp/sparseplan.deb
# apt resolves the package's Depends: exactly the runtime libraries, nothing from the build stage.
RUN apt-get update -q && apt-get install -y -q --no-install-recommends /tmp/sparseplan.deb ca-certificates \
    && rm -rf /var/lib/apt/lists/* /tmp/sparseplan.deb
COPY deploy/config/server.json /etc/sparseplan/server.json
# OSMesa (the simulated robot's renderer) would try to create a shader cache in $HOME.
ENV MESA_SHADER_CACHE_DISABLE=true
USER 65532:65532
EXPOSE 50051 8080 9464
# Plaintext on the pod network only with the explicit flag; deploy/k8s mounts TLS and keys instead.
ENTRYPOINT ["sparseplan-server", "--config", "/etc/sparseplan/server.json"]
CMD ["--allow-insecure-remote"]
