# loopbend service image: installs the package with pip by name, as ./dev does, and runs it.
FROM python:3.11-slim AS build
WORKDIR /src
COPY pyproject.toml README.md ./
COPY app ./app
COPY solver ./solver
RUN python -m venv /opt/venv \
 && /opt/venv/bin/python -m pip install --no-cache-dir --upgrade pip \
 && /opt/venv/bin/python -m pip install --no-cache-dir .

FROM python:3.11-slim
COPY --from=build /opt/venv /opt/venv
RUN useradd --create-home --uid 10001 loopbend
USER loopbend
WORKDIR /home/loopbend
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    LOOPBEND_HOST=0.0.0.0 \
    LOOPBEND_PORT=8000 \
    LOOPBEND_WORKERS=1 \
    LOOPBEND_SOLVER_PROCESSES=2
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
  CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('LOOPBEND_PORT', '8000') + '/healthz', timeout=4)" || exit 1
CMD ["loopbend", "serve"]
