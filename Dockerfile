# One image for every ltl-fleet service: router, sim, recorder, agents, bridges.
FROM python:3.11-slim
RUN apt-get update \
    && apt-get install -y --no-install-recommends openssl \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY protocol protocol
COPY agents agents
COPY sim sim
COPY hil hil
COPY mocap_bridge mocap_bridge
COPY hebi_bridge hebi_bridge
COPY fleet fleet
COPY broker_config broker_config
COPY scenarios scenarios
RUN pip install --no-cache-dir .
ENTRYPOINT ["ltl-fleet"]
