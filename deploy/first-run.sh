#!/bin/sh
# The secrets of a docker compose deployment, made once on the machine that runs it (never committed):
#
#   deploy/first-run.sh [DIR]          (DIR: the checkout, by default the one this script is in)
#
# DIR/.env             the variables docker-compose.yml requires (compose reads .env by itself):
#                      database, admin and Zenoh passwords (a router's too: zenoh-2 logs in to
#                      zenoh-1 as user router), the token signing key
# DIR/deploy/secrets/  credentials.txt (the Zenoh router's user/password file) and tls/ (a private CA,
#                      the router's certificate, and one client certificate per backend and mower)
# Everything is owner-only (the containers read it as root). The admin password is printed once. Run it again only after deleting .env and deploy/secrets/.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
dir=${1:-$(dirname "$here")}
env_file="$dir/.env"
secrets="$dir/deploy/secrets"
if [ -e "$env_file" ] || [ -e "$secrets" ]; then
  echo "first-run: $env_file or $secrets exists already; delete both to make new secrets" >&2
  exit 2
fi
command -v openssl >/dev/null || { echo "first-run: openssl is not installed" >&2; exit 2; }
umask 077
rand() { openssl rand -base64 48 | tr -d '\n/+=' | cut -c1-"$1"; }

admin=$(rand 24)
backend=$(rand 32)
sim1=$(rand 32)
sim2=$(rand 32)
router=$(rand 32)
mkdir -p "$secrets"
cat > "$env_file" <<END
POSTGRES_PASSWORD=$(rand 32)
MOWFLEET_ADMIN_PASSWORD=$admin
MOWFLEET_SECRET_KEY=$(rand 64)
ZENOH_BACKEND_PASSWORD=$backend
ZENOH_SIM1_PASSWORD=$sim1
ZENOH_SIM2_PASSWORD=$sim2
ZENOH_ROUTER_PASSWORD=$router
END
printf 'backend:%s\nsim-1:%s\nsim-2:%s\nrouter:%s\n' "$backend" "$sim1" "$sim2" "$router" \
  > "$secrets/credentials.txt"
# one router certificate for both routers of the mesh (each also shows it to the other when it connects)
"$here/make-certs.sh" "$secrets/tls" --router-name zenoh-1 --router-name zenoh-2 --router-name zenoh \
  --router-name localhost --router-name 127.0.0.1 --client backend --client sim-1 --client sim-2 >/dev/null
echo "first-run: secrets in $env_file and $secrets"
echo "first-run: user admin, password $admin"
