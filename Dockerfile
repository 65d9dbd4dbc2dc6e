# One image for every tandem process (router, recorder, planner, central_mpc, robot_agent,
# simulator); docker-compose.yml picks the command. Build with docker/build.sh, which first
# makes the registry-free base (docker/build-base.sh) and passes this machine's pip settings.
# With a registry, any Python >= 3.11 Debian base does:
#   docker build --build-arg BASE_IMAGE=python:3.11-slim-bookworm -t tandem:latest .
ARG BASE_IMAGE=tandem-base:bookworm

FROM ${BASE_IMAGE} AS build
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1 PIP_DEFAULT_TIMEOUT=180
# docker/.build/pip.conf (+ CA bundle) exists when docker/build.sh generated it.
COPY docker/ /tmp/docker/
RUN python3 -m venv /opt/venv
# Only the dependencies (from pyproject.toml) and the build backend go into this venv, so the
# big venv layer of the final image stays cached when the code changes.
COPY pyproject.toml /src/
RUN set -e; \
    if [ -f /tmp/docker/.build/pip.conf ]; then export PIP_CONFIG_FILE=/tmp/docker/.build/pip.conf; fi; \
    python3 -c "import tomllib; p = tomllib.load(open('/src/pyproject.toml', 'rb')); print('\n'.join(p['build-system']['requires'] + p['project']['dependencies']))" > /tmp/requirements.txt; \
    /opt/venv/bin/pip install -r /tmp/requirements.txt

FROM ${BASE_IMAGE}
COPY --from=build /opt/venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    TANDEM_ZENOH_CONNECT=tls/router:7447 \
    TANDEM_ROUTER_LISTEN=tls/0.0.0.0:7447 \
    TANDEM_HOST=router
# The services run from /app (python -m services.<name>): the scenarios and assets are found
# next to the code, as in a checkout.
WORKDIR /app
COPY pyproject.toml README.md ./
COPY common common
COPY services services
COPY benchmarks benchmarks
COPY reproduction reproduction
COPY campaign campaign
COPY campaigns campaigns
COPY scenarios scenarios
# tandem itself (the `tandem` command, its version in the run metadata): no index needed.
RUN pip install --no-deps --no-build-isolation --no-index --no-cache-dir /app \
    && rm -rf /app/build /app/*.egg-info
RUN mkdir -p /app/runs
LABEL org.tandem.stage=final
CMD ["python", "-m", "common.router"]
