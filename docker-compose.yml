# The whole tandem deployment, one container per process, all from the one image tandem:latest.
#
#   docker/build.sh          # once: base image (no registry needed) + tandem:latest
#   tandem certs secrets --host router=router,localhost,127.0.0.1   # once: CA, cert, passwords
#   docker-compose up        # Compose v1 (this machine); with Compose v2: docker compose up
#
# Secure: the router listens on tls/0.0.0.0:7447 inside its container (published on the
# host's 127.0.0.1:7447 only), asks every client for a certificate of the CA in ./secrets
# (TANDEM_SECRETS_DIR, mounted read-only) and its password, and applies the access control
# generated from common/keys.py; every service connects to tls/router:7447 as itself. The
# simulator runs the scenario in lockstep and waits for a goal, e.g. from the host:
#   zenoh --config secrets/operator.json5 put -k tandem/cmd/goal \
#         -v '{"x": 2.1, "y": 2.1, "yaw": 1.5708}'
# The recorder writes the MCAP into ./runs (TANDEM_RUNS_DIR) and serves the Rerun web viewer
# on http://127.0.0.1:9090 (gRPC 9876). `docker-compose down` stops everything with SIGTERM;
# the recorder finishes its file. See docs/docker.md.
#
# Restarts match `tandem up`'s policy: the router, the recorder and the planner restart when
# they fail (on-failure, at most 5 times, Docker's own back-off doubling from 100 ms); the
# simulator, the MPC and the agents do not (restart: "no"); add `restart: on-failure:5` to one
# of them to restart it too. Docker cannot exclude an exit status: a service that refuses to
# start because its name is alive on the router (exit 3) is retried up to the limit.
#
# Environment (all optional): TANDEM_SECRETS_DIR (the `tandem certs` folder, default
# ./secrets, never committed), TANDEM_SCENARIO (path inside the image, default
# scenarios/default.toml), TANDEM_ROOT (key root), TANDEM_RUNS_DIR, TANDEM_WEB_PORT,
# TANDEM_GRPC_PORT (host ports of the viewer), TANDEM_RECORDER_USER (uid:gid owning the MCAP).
version: "2.4"

x-tandem: &tandem
  image: tandem:latest
  build: .
  environment:
    TANDEM_ZENOH_CONNECT: tls/router:7447
    TANDEM_ROOT: ${TANDEM_ROOT:-tandem}
    TANDEM_SECRETS: /run/tandem-secrets
    TANDEM_HOST: router
  volumes:
    - ${TANDEM_SECRETS_DIR:-./secrets}:/run/tandem-secrets:ro
  stop_signal: SIGTERM
  stop_grace_period: 20s

x-after-router: &after-router
  router:
    condition: service_healthy
  recorder:
    condition: service_started

services:
  router:
    <<: *tandem
    command: ["python", "-m", "common.router", "--listen", "tls/0.0.0.0:7447"]
    restart: on-failure:5
    ports:
      - "127.0.0.1:7447:7447"
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 7447), 1)"]
      interval: 2s
      timeout: 5s
      retries: 30
      start_period: 2s

  recorder:
    <<: *tandem
    command:
      - python
      - -m
      - services.recorder
      - --out
      - /app/runs
      - --scenario
      - ${TANDEM_SCENARIO:-scenarios/default.toml}
      - --rerun
      - serve
      - --grpc-port
      - "9876"
      - --web-port
      - "9090"
    user: ${TANDEM_RECORDER_USER:-0:0}
    restart: on-failure:5
    volumes:
      - ${TANDEM_SECRETS_DIR:-./secrets}:/run/tandem-secrets:ro
      - ${TANDEM_RUNS_DIR:-./runs}:/app/runs
    ports:
      - "127.0.0.1:${TANDEM_WEB_PORT:-9090}:9090"
      - "127.0.0.1:${TANDEM_GRPC_PORT:-9876}:9876"
    stop_grace_period: 60s
    depends_on:
      router:
        condition: service_healthy

  planner:
    <<: *tandem
    command: ["python", "-m", "services.planner", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    restart: on-failure:5
    depends_on: *after-router

  central_mpc:
    <<: *tandem
    command: ["python", "-m", "services.central_mpc", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    restart: "no"
    depends_on: *after-router

  robot_agent_1:
    <<: *tandem
    command: ["python", "-m", "services.robot_agent", "--robot", "1", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    restart: "no"
    depends_on: *after-router

  robot_agent_2:
    <<: *tandem
    command: ["python", "-m", "services.robot_agent", "--robot", "2", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    restart: "no"
    depends_on: *after-router

  simulator:
    <<: *tandem
    # Lockstep; starts once the MPC and both agents are alive, then waits for a goal.
    restart: "no"
    command: ["python", "-m", "services.simulator", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    depends_on:
      router:
        condition: service_healthy
      recorder:
        condition: service_started
      planner:
        condition: service_started
      central_mpc:
        condition: service_started
      robot_agent_1:
        condition: service_started
      robot_agent_2:
        condition: service_started
