# A real deployment of mowfleet: PostgreSQL, a Zenoh router (TLS with client certificates, user/password
# authentication, access control), the backend, and simulated mowers that connect through the router
# like real ones.
#   deploy/first-run.sh         once: makes .env (passwords, signing key) and deploy/secrets/ (Zenoh
#                               passwords, a private CA and certificates); prints the admin password
#   docker compose up -d        then open http://localhost:8000 (user admin)
# Nothing here has a default: without .env, compose refuses to start and says what is missing.

x-mower-tls: &mower-tls
  MOWER_ZENOH_TLS_ROOT_CA: /run/mowfleet/tls/ca.pem

services:
  db:
    image: postgres:16
    environment:
      POSTGRES_DB: mowfleet
      POSTGRES_USER: mowfleet
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?run deploy/first-run.sh first}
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
      - ./deploy/secrets:/etc/zenoh/secrets:ro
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
      MOWFLEET_DATABASE_URL: postgresql+psycopg://mowfleet:${POSTGRES_PASSWORD:?run deploy/first-run.sh first}@db:5432/mowfleet
      MOWFLEET_ADMIN_PASSWORD: ${MOWFLEET_ADMIN_PASSWORD:?run deploy/first-run.sh first}
      MOWFLEET_SECRET_KEY: ${MOWFLEET_SECRET_KEY:?run deploy/first-run.sh first}
      MOWFLEET_ZENOH_MODE: client
      MOWFLEET_ZENOH_CONNECT: tls/zenoh:7447
      MOWFLEET_ZENOH_USER: backend
      MOWFLEET_ZENOH_PASSWORD: ${ZENOH_BACKEND_PASSWORD:?run deploy/first-run.sh first}
      MOWFLEET_ZENOH_TLS_ROOT_CA: /run/mowfleet/tls/ca.pem
      MOWFLEET_ZENOH_TLS_CERT: /run/mowfleet/tls/backend.pem
      MOWFLEET_ZENOH_TLS_KEY: /run/mowfleet/tls/backend-key.pem
      MOWFLEET_TILE_URL: ${MOWFLEET_TILE_URL:-}
      MOWFLEET_CORS_ORIGINS: '[]'
    ports:
      - "8000:8000"
    volumes:
      - backenddata:/data
      - ./deploy/secrets/tls:/run/mowfleet/tls:ro

  mower-sim-1:
    build: .
    command: ["mower-agent", "run", "--id", "sim-1", "--sim", "--zenoh", "tls/zenoh:7447"]
    depends_on:
      - zenoh
    environment:
      <<: *mower-tls
      MOWER_ZENOH_USER: sim-1
      MOWER_ZENOH_PASSWORD: ${ZENOH_SIM1_PASSWORD:?run deploy/first-run.sh first}
      MOWER_ZENOH_TLS_CERT: /run/mowfleet/tls/sim-1.pem
      MOWER_ZENOH_TLS_KEY: /run/mowfleet/tls/sim-1-key.pem
    volumes:
      - ./deploy/secrets/tls:/run/mowfleet/tls:ro

  mower-sim-2:
    build: .
    command: ["mower-agent", "run", "--id", "sim-2", "--sim", "--zenoh", "tls/zenoh:7447"]
    depends_on:
      - zenoh
    environment:
      <<: *mower-tls
      MOWER_ZENOH_USER: sim-2
      MOWER_ZENOH_PASSWORD: ${ZENOH_SIM2_PASSWORD:?run deploy/first-run.sh first}
      MOWER_ZENOH_TLS_CERT: /run/mowfleet/tls/sim-2.pem
      MOWER_ZENOH_TLS_KEY: /run/mowfleet/tls/sim-2-key.pem
    volumes:
      - ./deploy/secrets/tls:/run/mowfleet/tls:ro

volumes:
  pgdata:
  backenddata:
