#!/usr/bin/env bash
# Make the certificates of the secure recipe (README, "Two machines"): one certificate authority and
# one certificate per participant, its common name the participant's role (plant, controller,
# orchestrator), which is what the plant's access control matches.
#
#   docs/deploy/make_certs.sh DIR [SAN ...]
#
# DIR gets ca.pem (give it to every machine), ca.key (keep it off the machines; it signs new
# certificates), and ROLE.pem / ROLE.key for each role (each machine gets only its own key).
# Each SAN (e.g. IP:192.168.1.20 or DNS:plant.lan) names an address the clients use to reach the
# plant; its certificate always holds IP:127.0.0.1 and DNS:localhost too. Running it again in
# the same DIR keeps the CA and re-issues the participants' certificates.
set -euo pipefail

if [[ $# -lt 1 || "$1" == -* ]]; then
    echo "usage: $0 DIR [SAN ...]   (SAN like IP:192.168.1.20 or DNS:plant.lan)" >&2
    exit 2
fi
dir="$1"
shift
sans="IP:127.0.0.1,DNS:localhost"
for san in "$@"; do
    case "$san" in
        IP:*|DNS:*) sans="$sans,$san" ;;
        *) echo "$0: SAN '$san' must start with IP: or DNS:" >&2; exit 2 ;;
    esac
done
days=825
mkdir -p "$dir"
umask 077

key() {  # an EC P-256 key in PKCS#8 PEM, which zenoh's TLS (rustls) reads
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null
}

if [[ ! -f "$dir/ca.key" ]]; then
    key "$dir/ca.key"
    openssl req -x509 -new -key "$dir/ca.key" -sha256 -days "$days" -subj "/CN=cosim deployment CA" \
        -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
        -out "$dir/ca.pem" 2>/dev/null
fi

issue() {  # issue ROLE SUBJECT_ALT_NAMES
    local role="$1" alt="$2" ext
    ext="$(mktemp)"
    trap 'rm -f "$ext"' RETURN
    printf '%s\n' "basicConstraints=critical,CA:FALSE" "keyUsage=critical,digitalSignature" \
        "extendedKeyUsage=serverAuth,clientAuth" "subjectAltName=$alt" >"$ext"
    key "$dir/$role.key"
    openssl req -new -key "$dir/$role.key" -subj "/CN=$role" -out "$dir/$role.csr" 2>/dev/null
    openssl x509 -req -in "$dir/$role.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca.key" -CAcreateserial \
        -days "$days" -sha256 -extfile "$ext" -out "$dir/$role.pem" 2>/dev/null
    rm -f "$dir/$role.csr"
}

issue plant "$sans"
issue controller "DNS:controller"
issue orchestrator "DNS:orchestrator"
chmod 644 "$dir"/*.pem
echo "certificates in $dir: ca.pem, plant, controller and orchestrator (.pem and .key); plant SANs: $sans"
