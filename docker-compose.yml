# The whole tandem deployment as the paper's Fig. 2 (placements/compose.toml, which is
# placements/fig2.toml with each host's address), one container per process, all from the one
# image tandem:latest.
#
#   docker/build.sh          # once: base image (no registry needed) + tandem:latest
#   tandem certs secrets --placement placements/compose.toml --endpoint tls/127.0.0.1:7447
#                            # once: CA, certificates, passwords, secrets/operator.json5
#   docker-compose up        # Compose v1 (this machine); with Compose v2: docker compose up
#
# Hosts are Docker networks: central (recorder, planner, central_mpc), robot1 (robot_agent_1),
# robot2 (robot_agent_2) and world (simulator). Each host has a router, `router-<host>`, and
# its services are on its network only and connect to that router (TANDEM_ZENOH_CONNECT,
# presenting the host's certificate, TANDEM_HOST). Only routers bridge networks, as the
# placement's uplinks say: router-robot1 and router-robot2 also join central and connect to
# router-central (the robots' Wi-Fi); router-world also joins robot1 and robot2 and connects
# to both robots' routers (each robot's internal bus). A service reaches only the routers on
# its network: Docker's DNS does not answer the others' names there, and Docker drops traffic
# between networks (robot_agent_1 reaches router-robot1 and router-world, never router-central).
#
# Secure on every link: each router listens on tls/0.0.0.0:7447 with its certificate
# `router.<host>` (it answers to the router's container name), asks every client, service or
# router, for a certificate of the CA in ./secrets (TANDEM_SECRETS_DIR; each container mounts
# its host's share, secrets/per-host/<host>, read-only) and its password, and applies the access control generated from common/keys.py. router-central
# is published on the host's 127.0.0.1:7447 only, for the operator. The simulator runs the
# scenario in lockstep and waits for a goal, e.g. from the host:
#   zenoh --config secrets/operator.json5 put -k tandem/cmd/goal \
#         -v '{"x": 2.1, "y": 2.1, "yaw": 1.5708}'
# The recorder writes the MCAP into ./runs (TANDEM_RUNS_DIR) and serves the Rerun web viewer
# on http://127.0.0.1:9090 (gRPC 9876). `docker-compose down` stops everything with SIGTERM;
# the recorder finishes its file. See docs/docker.md.
#
# Restarts match `tandem up`'s policy: the routers, the recorder and the planner restart when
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

x-env: &env
  TANDEM_ROOT: ${TANDEM_ROOT:-tandem}
  TANDEM_SECRETS: /run/tandem-secrets

x-tandem: &tandem
  image: tandem:latest
  build: .
  stop_signal: SIGTERM
  stop_grace_period: 20s

x-router: &router
  <<: *tandem
  restart: on-failure:5
  healthcheck:
    test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 7447), 1)"]
    interval: 2s
    timeout: 5s
    retries: 30
    start_period: 2s

x-central: &central
  <<: *tandem
  environment:
    <<: *env
    TANDEM_HOST: central
    TANDEM_ZENOH_CONNECT: tls/router-central:7447
  networks: [central]
  volumes:
    - ${TANDEM_SECRETS_DIR:-./secrets}/per-host/central:/run/tandem-secrets:ro
  depends_on:
    router-central:
      condition: service_healthy
    recorder:
      condition: service_started

services:
  # -- routers: one per host, the only containers on more than one network --------------------
  # They start together, as `tandem up --placement` starts them: a router retries its uplinks
  # until they answer (zenoh's default for routers), and no service needs another host's router
  # before its own links.
  router-central:
    <<: *router
    environment:
      <<: *env
      TANDEM_HOST: router.central
    command: ["python", "-m", "common.router", "--listen", "tls/0.0.0.0:7447"]
    networks: [central]
    volumes:
      - ${TANDEM_SECRETS_DIR:-./secrets}/per-host/central:/run/tandem-secrets:ro
    ports:
      - "127.0.0.1:7447:7447"

  router-robot1:
    <<: *router
    environment:
      <<: *env
      TANDEM_HOST: router.robot1
    command:
      ["python", "-m", "common.router", "--listen", "tls/0.0.0.0:7447",
       "--connect", "tls/router-central:7447"]
    networks: [robot1, central]
    volumes:
      - ${TANDEM_SECRETS_DIR:-./secrets}/per-host/robot1:/run/tandem-secrets:ro

  router-robot2:
    <<: *router
    environment:
      <<: *env
      TANDEM_HOST: router.robot2
    command:
      ["python", "-m", "common.router", "--listen", "tls/0.0.0.0:7447",
       "--connect", "tls/router-central:7447"]
    networks: [robot2, central]
    volumes:
      - ${TANDEM_SECRETS_DIR:-./secrets}/per-host/robot2:/run/tandem-secrets:ro

  router-world:
    <<: *router
    environment:
      <<: *env
      TANDEM_HOST: router.world
    command:
      ["python", "-m", "common.router", "--listen", "tls/0.0.0.0:7447",
       "--connect", "tls/router-robot1:7447", "--connect", "tls/router-robot2:7447"]
    networks: [world, robot1, robot2]
    volumes:
      - ${TANDEM_SECRETS_DIR:-./secrets}/per-host/world:/run/tandem-secrets:ro

  # -- central: the external PC ---------------------------------------------------------------
  recorder:
    <<: *central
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
      - ${TANDEM_SECRETS_DIR:-./secrets}/per-host/central:/run/tandem-secrets:ro
      - ${TANDEM_RUNS_DIR:-./runs}:/app/runs
    ports:
      - "127.0.0.1:${TANDEM_WEB_PORT:-9090}:9090"
      - "127.0.0.1:${TANDEM_GRPC_PORT:-9876}:9876"
    stop_grace_period: 60s
    depends_on:
      router-central:
        condition: service_healthy

  planner:
    <<: *central
    command: ["python", "-m", "services.planner", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    restart: on-failure:5

  central_mpc:
    <<: *central
    command: ["python", "-m", "services.central_mpc", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    restart: "no"

  # -- each robot's computer ------------------------------------------------------------------
  robot_agent_1:
    <<: *tandem
    environment:
      <<: *env
      TANDEM_HOST: robot1
      TANDEM_ZENOH_CONNECT: tls/router-robot1:7447
    command: ["python", "-m", "services.robot_agent", "--robot", "1", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    restart: "no"
    networks: [robot1]
    volumes:
      - ${TANDEM_SECRETS_DIR:-./secrets}/per-host/robot1:/run/tandem-secrets:ro
    depends_on:
      router-robot1:
        condition: service_healthy
      recorder:
        condition: service_started

  robot_agent_2:
    <<: *tandem
    environment:
      <<: *env
      TANDEM_HOST: robot2
      TANDEM_ZENOH_CONNECT: tls/router-robot2:7447
    command: ["python", "-m", "services.robot_agent", "--robot", "2", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    restart: "no"
    networks: [robot2]
    volumes:
      - ${TANDEM_SECRETS_DIR:-./secrets}/per-host/robot2:/run/tandem-secrets:ro
    depends_on:
      router-robot2:
        condition: service_healthy
      recorder:
        condition: service_started

  # -- world: the simulator, standing in for both robots' hardware ----------------------------
  simulator:
    <<: *tandem
    environment:
      <<: *env
      TANDEM_HOST: world
      TANDEM_ZENOH_CONNECT: tls/router-world:7447
    # Lockstep; starts once the MPC and both agents are alive, then waits for a goal.
    command: ["python", "-m", "services.simulator", "--scenario", "${TANDEM_SCENARIO:-scenarios/default.toml}"]
    restart: "no"
    networks: [world]
    volumes:
      - ${TANDEM_SECRETS_DIR:-./secrets}/per-host/world:/run/tandem-secrets:ro
    depends_on:
      router-world:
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

# One network per host of the placement. Only central reaches the host (the ports above); the
# others are internal: nothing on them reaches outside its network but through the routers.
networks:
  central:
  robot1:
    internal: true
  robot2:
    internal: true
  world:
    internal: true
