# loopbend service image. Stage 1 installs the package (by name, with pip, as ./dev does)
# into a virtualenv; stage 2 copies that virtualenv into a slim runtime that runs as an
# unprivileged user. Size it with the LOOPBEND_* variables (README: Configuration), e.g.
#   docker build -t loopbend . && docker run -p 8000:8000 -e LOOPBEND_SOLVER_PROCESSES=4 loopbend
FROM python:3.11-slim AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
COPY pyproject.toml README.md ./
COPY app ./app
COPY solver ./solver
RUN python -m venv /opt/venv \
 && /opt/venv/bin/python -m pip install --upgrade pip \
 && /opt/venv/bin/python -m pip install .

FROM python:3.11-slim AS runtime
# A C compiler lets the solver compile its CasADi rollout at worker start (optimisation is
# several times faster); without one it uses CasADi's virtual machine (LOOPBEND_JIT=0 forces
# that and drops the need for gcc).
RUN apt-get update \
 && apt-get install -y --no-install-recommends gcc libc6-dev \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --create-home --uid 10001 --shell /usr/sbin/nologin loopbend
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
    LOOPBEND_DATA_DIR=/home/loopbend/data
# Plans, jobs and API-key hashes (SQLite); mount a volume here, or set LOOPBEND_DATABASE_URL.
RUN mkdir -p /home/loopbend/data
VOLUME ["/home/loopbend/data"]
EXPOSE 8000
# Liveness only; route traffic on GET /readyz (solver workers built and accepting).
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
  CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('LOOPBEND_PORT', '8000') + '/healthz', timeout=4)"]
# SIGTERM: uvicorn finishes in-flight requests, then the lifespan stops the solver workers.
STOPSIGNAL SIGTERM
CMD ["loopbend", "serve"]
