#!/bin/sh
# A private certificate authority and the certificates of the fleet link (Zenoh over TLS).
#
#   deploy/make-certs.sh DIR [--router-name NAME]... [--client NAME]...
#
# DIR gets ca.pem (give it to everyone: it is how the router is recognised), ca-key.pem (keep it
# offline: it signs new certificates), router.pem/router-key.pem (the router's certificate, valid for
# every --router-name, as DNS names or IP addresses) and NAME.pem/NAME-key.pem per --client (a backend
# or a mower, for mutual TLS: the router then knows each by its certificate). Without --router-name
# the router is named zenoh, localhost and 127.0.0.1. An existing CA in DIR is reused, so adding a
# mower later is `deploy/make-certs.sh DIR --client mower-7`. Keys are made owner-only (umask 077).
set -eu
[ $# -ge 1 ] || { echo "usage: $0 DIR [--router-name NAME]... [--client NAME]..." >&2; exit 2; }
command -v openssl >/dev/null || { echo "make-certs: openssl is not installed" >&2; exit 2; }
dir=$1; shift
names=""; clients=""
while [ $# -gt 0 ]; do
  case $1 in
    --router-name) [ $# -ge 2 ] || { echo "make-certs: --router-name needs a value" >&2; exit 2; }
                   names="$names $2"; shift 2 ;;
    --client) [ $# -ge 2 ] || { echo "make-certs: --client needs a value" >&2; exit 2; }
              clients="$clients $2"; shift 2 ;;
    *) echo "make-certs: unknown argument $1" >&2; exit 2 ;;
  esac
done
[ -n "$names" ] || names="zenoh localhost 127.0.0.1"
umask 077
mkdir -p "$dir"
days=825

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

if [ ! -f "$dir/ca.pem" ]; then
  key "$dir/ca-key.pem"
  openssl req -x509 -new -key "$dir/ca-key.pem" -sha256 -days 3650 -subj "/CN=mowfleet fleet CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -out "$dir/ca.pem"
fi

# sign NAME SAN EXTENDED_KEY_USAGE
sign() {
  key "$dir/$1-key.pem"
  openssl req -new -key "$dir/$1-key.pem" -subj "/CN=$1" -out "$dir/$1.csr"
  printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=%s\nsubjectAltName=%s\n' \
    "$3" "$2" > "$dir/$1.ext"
  openssl x509 -req -in "$dir/$1.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca-key.pem" -CAcreateserial \
    -sha256 -days $days -extfile "$dir/$1.ext" -out "$dir/$1.pem" 2>/dev/null
  rm -f "$dir/$1.csr" "$dir/$1.ext"
}

san=""
for n in $names; do
  case $n in
    *[!0-9.]*) entry="DNS:$n" ;;
    *) entry="IP:$n" ;;
  esac
  san="${san:+$san,}$entry"
done
# serverAuth for its clients, clientAuth for the router it joins in a mesh (mutual TLS there too)
sign router "$san" serverAuth,clientAuth
for c in $clients; do
  case $c in
    *[!A-Za-z0-9_.-]*|router|ca) echo "make-certs: bad client name $c" >&2; exit 2 ;;
  esac
  sign "$c" "DNS:$c" clientAuth
done
chmod 644 "$dir/ca.pem" "$dir"/*.pem 2>/dev/null || true
chmod 600 "$dir"/*-key.pem
echo "make-certs: certificates in $dir"
