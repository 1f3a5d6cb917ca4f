# A real deployment of mowfleet: PostgreSQL, two Zenoh routers in a mesh (each with TLS and client
# certificates, user/password authentication, access control), two backend replicas behind nginx, and
# simulated mowers that connect through the routers like real ones. Losing a router or a replica halts no
# mower: each client knows both routers, and the surviving replica takes over the other's mowers.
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

  # the routers: zenoh-1 as configured, zenoh-2 the same configuration joined to zenoh-1 (a mesh)
  zenoh-1:
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/etc/zenoh/router.json5"]
    volumes: &router-volumes
      - ./deploy/zenoh:/etc/zenoh:ro
      - ./deploy/secrets:/etc/zenoh/secrets:ro
    ports:
      - "7447:7447"

  zenoh-2:
    image: eclipse/zenoh:1.10.2
    command:
      - "-c"
      - "/etc/zenoh/router.json5"
      - "--cfg"
      - 'connect/endpoints:["tls/zenoh-1:7447"]'
      - "--cfg"
      - 'transport/auth/usrpwd/user:"router"'
      - "--cfg"
      - 'transport/auth/usrpwd/password:"${ZENOH_ROUTER_PASSWORD:?run deploy/first-run.sh first}"'
    depends_on:
      - zenoh-1
    volumes: *router-volumes
    ports:
      - "7448:7447"

  # the replicas: the same backend with a name of its own; each starts on another router, knows both
  backend-1: &backend
    build: .
    command: ["mowfleet", "serve", "--host", "0.0.0.0", "--port", "8000", "--sim-mowers", "0"]
    depends_on:
      db:
        condition: service_healthy
      zenoh-1:
        condition: service_started
      zenoh-2:
        condition: service_started
    environment: &backend-env
      MOWFLEET_REPLICA_ID: backend-1
      MOWFLEET_DATABASE_URL: postgresql+psycopg://mowfleet:${POSTGRES_PASSWORD:?run deploy/first-run.sh first}@db:5432/mowfleet
      MOWFLEET_ADMIN_PASSWORD: ${MOWFLEET_ADMIN_PASSWORD:?run deploy/first-run.sh first}
      MOWFLEET_SECRET_KEY: ${MOWFLEET_SECRET_KEY:?run deploy/first-run.sh first}
      MOWFLEET_ZENOH_MODE: client
      MOWFLEET_ZENOH_CONNECT: tls/zenoh-1:7447,tls/zenoh-2:7447
      MOWFLEET_ZENOH_USER: backend
      MOWFLEET_ZENOH_PASSWORD: ${ZENOH_BACKEND_PASSWORD:?run deploy/first-run.sh first}
      MOWFLEET_ZENOH_TLS_ROOT_CA: /run/mowfleet/tls/ca.pem
      MOWFLEET_ZENOH_TLS_CERT: /run/mowfleet/tls/backend.pem
      MOWFLEET_ZENOH_TLS_KEY: /run/mowfleet/tls/backend-key.pem
      MOWFLEET_TILE_URL: ${MOWFLEET_TILE_URL:-}
      MOWFLEET_CORS_ORIGINS: '[]'
      # only the proxy's X-Forwarded-For names a client (the login limit and the audit log count by it)
      MOWFLEET_FORWARDED_ALLOW_IPS: 172.30.0.10
    volumes:
      - backenddata:/data
      - ./deploy/secrets/tls:/run/mowfleet/tls:ro

  backend-2:
    <<: *backend
    environment:
      <<: *backend-env
      MOWFLEET_REPLICA_ID: backend-2
      MOWFLEET_ZENOH_CONNECT: tls/zenoh-2:7447,tls/zenoh-1:7447

  proxy:
    image: nginx:1.27
    depends_on:
      - backend-1
      - backend-2
    volumes:
      - ./deploy/nginx/nginx.conf:/etc/nginx/nginx.conf:ro
    ports:
      - "8000:8000"
    networks:
      default:
        ipv4_address: 172.30.0.10  # the backends' MOWFLEET_FORWARDED_ALLOW_IPS

  mower-sim-1:
    build: .
    command: ["mower-agent", "run", "--id", "sim-1", "--sim", "--zenoh", "tls/zenoh-1:7447,tls/zenoh-2:7447"]
    depends_on:
      - zenoh-1
      - zenoh-2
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
    command: ["mower-agent", "run", "--id", "sim-2", "--sim", "--zenoh", "tls/zenoh-1:7447,tls/zenoh-2:7447"]
    depends_on:
      - zenoh-1
      - zenoh-2
    environment:
      <<: *mower-tls
      MOWER_ZENOH_USER: sim-2
      MOWER_ZENOH_PASSWORD: ${ZENOH_SIM2_PASSWORD:?run deploy/first-run.sh first}
      MOWER_ZENOH_TLS_CERT: /run/mowfleet/tls/sim-2.pem
      MOWER_ZENOH_TLS_KEY: /run/mowfleet/tls/sim-2-key.pem
    volumes:
      - ./deploy/secrets/tls:/run/mowfleet/tls:ro

networks:
  default:
    ipam:
      config:
        - subnet: 172.30.0.0/24
          ip_range: 172.30.0.128/25  # addresses given out to containers; the proxy's fixed one is outside

volumes:
  pgdata:
  backenddata:
