# loopbend service image. Stage 1 installs the package (by name, with pip, as ./dev does)
# into a virtualenv; stage 2 copies that virtualenv into a slim runtime that runs as an
# unprivileged user and carries the solver's compiled libraries, built here once. Size it
# with the LOOPBEND_* variables (README: Configuration), e.g.
#   docker build -t loopbend . && docker run -p 8000:8000 -e LOOPBEND_SOLVER_PROCESSES=4 loopbend
# Without an image registry or a package index (docs/OPERATIONS.md, "Building the image
# offline"; .ci/image does it):
#   docker build --build-arg BASE=local-bookworm-python --build-arg WHEELHOUSE=build/wheels .
# BASE: any Debian-like image with python3 (3.11+) and its venv module at /usr/bin or
# /usr/local/bin. WHEELHOUSE: a directory inside the build context holding the loopbend
# wheel and every dependency's (pip wheel --wheel-dir DIR .); empty: install from the index.
ARG BASE=python:3.11-slim

FROM ${BASE} AS build
ARG WHEELHOUSE=""
# One COPY and one RUN per stage where possible: each instruction is a full copy of the
# image's files with the vfs storage driver (.ci/image).
COPY . /src
RUN export PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 \
 && python3 -m venv /opt/venv \
 && if [ -n "$WHEELHOUSE" ]; then \
      /opt/venv/bin/python -m pip install --no-index --find-links "/src/$WHEELHOUSE" loopbend; \
    else \
      /opt/venv/bin/python -m pip install --upgrade pip \
      && /opt/venv/bin/python -m pip install /src; \
    fi

FROM ${BASE} AS runtime
# A C compiler lets the solver run compiled code (optimisation is several times faster);
# without one it uses CasADi's virtual machine (LOOPBEND_JIT=0 forces that and drops the
# need for gcc). A base that has gcc already (the offline one) needs no package index here.
# Plans, jobs and API-key hashes (SQLite) go to /home/loopbend/data: mount a volume there
# (owned by uid 10001), or set LOOPBEND_DATABASE_URL.
RUN if ! command -v gcc >/dev/null 2>&1; then \
      apt-get update \
      && apt-get install -y --no-install-recommends gcc libc6-dev \
      && rm -rf /var/lib/apt/lists/*; \
    fi \
 && useradd --create-home --uid 10001 --shell /usr/sbin/nologin loopbend \
 && install -d -o loopbend -g loopbend /home/loopbend/data
COPY --from=build /opt/venv /opt/venv
USER loopbend
WORKDIR /home/loopbend
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    LOOPBEND_HOST=0.0.0.0 \
    LOOPBEND_PORT=8000 \
    LOOPBEND_WORKERS=1 \
    LOOPBEND_SOLVER_PROCESSES=2 \
    LOOPBEND_DATA_DIR=/home/loopbend/data \
    LOOPBEND_BUILD_CACHE=/home/loopbend/build-cache
# The compiled solver libraries (solver.engine.build_cache), built now by one warm-up so
# that a container starts on them instead of running the compiler (minutes on 2 cores).
# They belong to uid 10001: run as another uid and they are compiled again at start.
RUN python -m app.prebuild
VOLUME ["/home/loopbend/data"]
EXPOSE 8000
# Liveness only; route traffic on GET /readyz (solver workers built and accepting).
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
  CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('LOOPBEND_PORT', '8000') + '/healthz', timeout=4)"]
# SIGTERM: uvicorn finishes in-flight requests, then the lifespan stops the solver workers.
STOPSIGNAL SIGTERM
CMD ["loopbend", "serve"]
