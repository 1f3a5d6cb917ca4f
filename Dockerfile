# mowfleet backend and onboard agent image (one image, two commands).
FROM node:20-bookworm-slim AS ui
WORKDIR /src/frontend
COPY frontend/ ./
RUN if [ -f package.json ]; then npm ci --no-audit --no-fund && npm run build; else mkdir -p dist; fi

FROM python:3.11-slim-bookworm
WORKDIR /app
COPY requirements.lock pyproject.toml README.md ./
RUN pip install --no-cache-dir -r requirements.lock
COPY backend/ backend/
COPY onboard_agent/ onboard_agent/
COPY protocol/ protocol/
COPY migrations/ migrations/
RUN pip install --no-cache-dir --no-deps -e .
COPY --from=ui /src/frontend/dist frontend/dist
ENV MOWFLEET_DATA_DIR=/data
VOLUME /data
EXPOSE 8000
CMD ["mowfleet", "serve", "--host", "0.0.0.0"]
