# A multi-robot run in containers: a router, the simulator, the recorder and one agent
# container per robot, all running the same `ltl-fleet` commands as on a workstation.
# Everyone connects to the router (multicast scouting is off in the docker configs).
#
#   SCENARIO=exp1_local docker compose up --build              # rosie0, rosie1
#   SCENARIO=exp2_local docker compose --profile three up      # rosie0..rosie2
#
# The recording lands in ./runs/compose.mcap.
x-ltl-fleet: &ltl-fleet
  build: .
  image: ltl-fleet:0.1.0
  volumes:
    - ./broker_config:/app/broker_config:ro
    - ./scenarios:/app/scenarios:ro
  restart: "no"

services:
  router:
    <<: *ltl-fleet
    command: ["router", "--config", "broker_config/router.docker.json5"]
    ports:
      - "127.0.0.1:7447:7447"

  sim:
    <<: *ltl-fleet
    command: ["sim", "--scenario", "${SCENARIO:-exp1_local}", "--config", "broker_config/client.docker.json5"]
    depends_on: [router]

  recorder:
    <<: *ltl-fleet
    command: ["record", "--scenario", "${SCENARIO:-exp1_local}", "-o", "runs/compose.mcap", "--config", "broker_config/client.docker.json5"]
    volumes:
      - ./broker_config:/app/broker_config:ro
      - ./scenarios:/app/scenarios:ro
      - ./runs:/app/runs
    depends_on: [router]

  rosie0:
    <<: *ltl-fleet
    command: ["agent", "--scenario", "${SCENARIO:-exp1_local}", "--robot", "rosie0", "--config", "broker_config/client.docker.json5"]
    depends_on: [router]

  rosie1:
    <<: *ltl-fleet
    command: ["agent", "--scenario", "${SCENARIO:-exp1_local}", "--robot", "rosie1", "--config", "broker_config/client.docker.json5"]
    depends_on: [router]

  rosie2:
    <<: *ltl-fleet
    profiles: ["three"]
    command: ["agent", "--scenario", "${SCENARIO:-exp1_local}", "--robot", "rosie2", "--config", "broker_config/client.docker.json5"]
    depends_on: [router]
