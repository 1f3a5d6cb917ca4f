# A real deployment of mowfleet: PostgreSQL, a Zenoh router with user/password authentication and access
# control, the backend, and simulated mowers that connect through the router like real ones.
#   docker compose up -d        then open http://localhost:8000  (user admin, password MOWFLEET_ADMIN_PASSWORD)
# Change every password below (and deploy/zenoh/credentials.txt) before exposing it to a network.

services:
  db:
    image: postgres:16
    environment:
      POSTGRES_DB: mowfleet
      POSTGRES_USER: mowfleet
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-change-me-db}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U mowfleet -d mowfleet"]
      interval: 5s
      timeout: 3s
      retries: 20

  zenoh:
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/etc/zenoh/router.json5"]
    volumes:
      - ./deploy/zenoh:/etc/zenoh:ro
    ports:
      - "7447:7447"

  backend:
    build: .
    command: ["mowfleet", "serve", "--host", "0.0.0.0", "--port", "8000", "--sim-mowers", "0"]
    depends_on:
      db:
        condition: service_healthy
      zenoh:
        condition: service_started
    environment:
      MOWFLEET_DATABASE_URL: postgresql+psycopg://mowfleet:${POSTGRES_PASSWORD:-change-me-db}@db:5432/mowfleet
      MOWFLEET_ADMIN_PASSWORD: ${MOWFLEET_ADMIN_PASSWORD:-change-me-admin}
      MOWFLEET_SECRET_KEY: ${MOWFLEET_SECRET_KEY:-change-me-to-a-long-random-string}
      MOWFLEET_ZENOH_MODE: client
      MOWFLEET_ZENOH_CONNECT: tcp/zenoh:7447
      MOWFLEET_ZENOH_USER: backend
      MOWFLEET_ZENOH_PASSWORD: ${ZENOH_BACKEND_PASSWORD:-change-me-backend}
      MOWFLEET_TILE_URL: ${MOWFLEET_TILE_URL:-}
      MOWFLEET_CORS_ORIGINS: '[]'
    ports:
      - "8000:8000"
    volumes:
      - backenddata:/data

  mower-sim-1: &sim-mower
    build: .
    command: ["mower-agent", "run", "--id", "sim-1", "--sim", "--zenoh", "tcp/zenoh:7447"]
    depends_on:
      - zenoh
    environment:
      MOWER_ZENOH_USER: sim-1
      MOWER_ZENOH_PASSWORD: ${ZENOH_SIM1_PASSWORD:-change-me-sim-1}

  mower-sim-2:
    <<: *sim-mower
    command: ["mower-agent", "run", "--id", "sim-2", "--sim", "--zenoh", "tcp/zenoh:7447"]
    environment:
      MOWER_ZENOH_USER: sim-2
      MOWER_ZENOH_PASSWORD: ${ZENOH_SIM2_PASSWORD:-change-me-sim-2}

volumes:
  pgdata:
  backenddata:
