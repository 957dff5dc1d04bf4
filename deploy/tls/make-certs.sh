#!/usr/bin/env bash
# Makes the certificates of a secure convey deployment: a certificate authority, the
# router's certificate (its names and addresses as subject alternative names), and one
# client certificate per identity. The identities are the names the router's access
# control (deploy/zenoh/tls/router.json5) grants rights to:
#
#   convey-operator  publishes operator commands
#   convey-planner   publishes executor commands and planner status, answers config
#   convey-robot     publishes robot state and status, executes executor commands
#   convey-config    changes the planner's configuration live
#   convey-study     runs study sessions: prompts the station, sets each reach up,
#                    holds the arm when a session stops; commands no motion
#   convey-observer  watches (dashboards): subscribes and reads, publishes nothing
#
# Usage: deploy/tls/make-certs.sh [--out DIR] [--days N] ROUTER_NAME_OR_IP...
#   e.g. deploy/tls/make-certs.sh --out /etc/convey/tls planner-host.local 192.168.1.10
# Keys are written mode 0600 and never committed; copy to each host only its own key
# and certificate plus ca.pem. An existing CA in DIR is reused, so new identities can
# be added later without re-issuing the others.
set -euo pipefail

out=/etc/convey/tls
days=825
router_names=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --days) days="$2"; shift 2 ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    -*) echo "make-certs.sh: unknown option $1" >&2; exit 2 ;;
    *) router_names+=("$1"); shift ;;
  esac
done
if [ ${#router_names[@]} -eq 0 ]; then
  echo "make-certs.sh: name the router host (a DNS name or an IP address the nodes connect to)" >&2
  exit 2
fi
case "$days" in ''|*[!0-9]*) echo "make-certs.sh: --days must be a number" >&2; exit 2 ;; esac
command -v openssl >/dev/null || { echo "make-certs.sh: openssl not found" >&2; exit 1; }

umask 077
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

if [ ! -f "$out/ca.pem" ] || [ ! -f "$out/ca-key.pem" ]; then
  key "$out/ca-key.pem"
  openssl req -x509 -new -key "$out/ca-key.pem" -sha256 -days "$days" \
    -subj "/CN=convey deployment CA" \
    -addext "basicConstraints=critical,CA:TRUE" \
    -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -out "$out/ca.pem"
fi

# sign NAME EXTENDED_KEY_USAGE SUBJECT_ALT_NAMES
sign() {
  local name=$1 usage=$2 sans=$3
  key "$out/$name-key.pem"
  openssl req -new -key "$out/$name-key.pem" -subj "/CN=$name" -out "$tmp/$name.csr"
  cat >"$tmp/$name.ext" <<EXT
basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=$usage
subjectAltName=$sans
EXT
  openssl x509 -req -in "$tmp/$name.csr" -CA "$out/ca.pem" -CAkey "$out/ca-key.pem" \
    -CAcreateserial -CAserial "$tmp/ca.srl" -days "$days" -sha256 \
    -extfile "$tmp/$name.ext" -out "$out/$name.pem" 2>/dev/null
}

sans=""
for n in "${router_names[@]}"; do
  if [[ "$n" =~ ^[0-9.]+$ || "$n" == *:* ]]; then entry="IP:$n"; else entry="DNS:$n"; fi
  sans="${sans:+$sans,}$entry"
done
sign convey-router serverAuth "$sans"
for id in convey-operator convey-planner convey-robot convey-config convey-observer convey-study; do
  sign "$id" clientAuth "DNS:$id"
done
chmod 0644 "$out"/*.pem
chmod 0600 "$out"/*-key.pem
echo "certificates for router ${router_names[*]} and 5 identities in $out"
