# phasecast: multi-stage Debian 12 image. Untested here (no Docker engine on our
# build machines); it uses the same packages and commands as tools/setup.sh.
FROM debian:12 AS build
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      build-essential cmake ninja-build pkg-config \
      libeigen3-dev libzmq3-dev cppzmq-dev libmsgpack-cxx-dev libspdlog-dev libfmt-dev \
      libcli11-dev libtomlplusplus-dev liblbfgspp-dev nlohmann-json3-dev zlib1g-dev \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DPHASECAST_BUILD_TESTS=OFF \
      -DCMAKE_INSTALL_PREFIX=/opt/phasecast \
    && cmake --build /build && cmake --install /build

FROM debian:12
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libzmq5 libspdlog1.10 libfmt9 zlib1g \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --no-create-home --shell /usr/sbin/nologin phasecast
COPY --from=build /opt/phasecast /opt/phasecast
COPY config/ /opt/phasecast/share/phasecast/
ENV PATH=/opt/phasecast/bin:$PATH
USER phasecast
# Pose frames in (SUB), forecasts out (PUB), control (REP): see PROTOCOL.md.
EXPOSE 5555 5556 5557
# The streaming daemon arrives with issue 4; until then the image runs the CLI.
ENTRYPOINT ["phasecast"]
CMD ["inspect", "/opt/phasecast/share/phasecast/default.pcm"]
