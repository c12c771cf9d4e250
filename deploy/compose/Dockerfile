# quadnav on Debian 12: the four executables a simulation benchmark runs (sim_service,
# controller_service, perception_service, quadnav), the shipped models and robot, the Cyclone DDS
# configs. Build from the repository root:
#
#   docker build -f deploy/compose/Dockerfile -t quadnav:bookworm .
#
# Two stages: `build` installs the packages of scripts/bootstrap (the project's only package
# list) and builds; the runtime stage installs only the packages holding the libraries the
# executables load (deploy/compose/runtime-packages), so compilers and headers stay behind.
# Warnings do not fail the image's build (QUADNAV_WERROR=OFF): the tests' RelWithDebInfo build
# keeps -Werror, and an optimiser's false positive at -O3 (GCC 12 once reported -Wrestrict
# inside libstdc++ here) should not stop a deployment.
# CI builds it and runs a benchmark on it (deploy/compose/smoke-here, deploy/compose/README.md).

FROM debian:bookworm AS build
ARG JOBS=4
ENV DEBIAN_FRONTEND=noninteractive
WORKDIR /src
# the packages first, in their own layer: a source change does not reinstall them
COPY scripts/bootstrap scripts/bootstrap
RUN scripts/bootstrap --packages-only && rm -rf /var/lib/apt/lists/*
COPY . .
RUN --mount=type=cache,target=/root/.cache/ccache \
    QUADNAV_BUILD_DIR=/src/build-image QUADNAV_JOBS="$JOBS" QUADNAV_WERROR=OFF \
    QUADNAV_CMAKE_ARGS="-DCMAKE_BUILD_TYPE=Release -DQUADNAV_BUILD_TESTS=OFF -DQUADNAV_BUILD_BENCH=OFF" \
    scripts/bootstrap
# the layout an install has: bin/ and share/quadnav/ (models, robots) side by side, which is
# where the executables look for their data (exe/../share/quadnav)
RUN mkdir -p /opt/quadnav/bin /opt/quadnav/share \
 && cp build-image/bin/sim_service build-image/bin/controller_service \
       build-image/bin/perception_service build-image/bin/quadnav /opt/quadnav/bin/ \
 && cp -r build-image/share/quadnav /opt/quadnav/share/ \
 && cp -r deploy/cyclonedds /opt/quadnav/share/quadnav/cyclonedds \
 && deploy/compose/runtime-packages /opt/quadnav/bin/* > /opt/quadnav/runtime-packages.txt

FROM debian:bookworm
ENV DEBIAN_FRONTEND=noninteractive
COPY --from=build /opt/quadnav/runtime-packages.txt /tmp/runtime-packages.txt
RUN apt-get update -qq \
 && xargs -a /tmp/runtime-packages.txt apt-get install -y -qq --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages.txt
# tests/deploy/compose_check maps these container paths back to the repository and build:
# /usr/local/bin -> BIN, /usr/local/share/quadnav/cyclonedds -> deploy/cyclonedds,
# /usr/local/share/quadnav -> BIN/../share/quadnav; keep the two in step
COPY --from=build /opt/quadnav/bin/ /usr/local/bin/
COPY --from=build /opt/quadnav/share/quadnav/ /usr/local/share/quadnav/
# a non-root user; /results (the benchmark's OUT volume) is its, and a fresh named volume
# mounted there takes the owner from the image
RUN useradd --uid 10001 --user-group --no-create-home --home-dir /results --shell /usr/sbin/nologin quadnav \
 && install -d -o quadnav -g quadnav /results
USER quadnav
WORKDIR /results
# smoke test at build time: every library resolves, the URDF and the shipped models load
RUN sim_service --check && controller_service --check && perception_service --check \
 && quadnav bench --help > /dev/null
