#!/usr/bin/env bash
# svla DDS-Security PKI for one deployment: two CAs, one identity per node, and the S/MIME-signed
# governance and permissions documents Fast DDS's built-in plugins read (OMG DDS-Security 1.1 §9.3,
# §9.4: builtin.PKI-DH, builtin.Access-Permissions). Only `openssl` (Debian's CLI) is needed.
#
#   tools/dds-pki/make-pki.sh --out DIR [--deployment NAME] [--domain N] [--days N]
#                             [--cameras front,wrist] [--service svla/infer_policy] [--test-intruders]
#
# Makes, under DIR (private keys 0600, in DIR/<node>/key.pem and DIR/ca/*_key.pem):
#   ca/identity_ca.pem        signs the identity certificates (PKI-DH)
#   ca/permissions_ca.pem     signs governance and permissions (Access-Permissions)
#   governance.xml / .p7s     domain N: no unauthenticated participants, discovery, liveliness, RTPS
#                             messages and every topic's data encrypted, read and write access checked
#   <node>/cert.pem key.pem permissions.xml permissions.p7s  for each node:
#     robot          publishes rt/joint_states, rt/svla/{action_chunk,executed_action,status} and the
#                    inference requests; subscribes to the cameras, rt/svla/estop and the replies
#     policy-server  subscribes to the requests, publishes the replies (the only one that may)
#     camera-<name>  publishes rt/camera/<name>/image/compressed (the only one that may), nothing else
#     operator       publishes rt/svla/estop (the only one that may); reads joint states and status
#   <node>/security.yaml      the dds.security block of that node's svla-run configuration
# --test-intruders adds two identities the tests use to show refusals:
#     intruder-camera  from the real identity CA with permissions that let it publish nothing on
#                      inputs (it may subscribe to rt/svla/status only)
#     intruder-forged  from the real identity CA, but its permissions (publish/subscribe everything)
#                      are signed by its own CA, which the deployment does not trust
# Certificates are valid for --days (default 365; the tests use 1). Run again to rotate everything.
set -euo pipefail

out="" deployment="svla" domain=0 days=365 cameras="front" service="svla/infer_policy" intruders=0
while [[ $# -gt 0 ]]; do
    case "$1" in
        --out) out="$2"; shift 2 ;;
        --deployment) deployment="$2"; shift 2 ;;
        --domain) domain="$2"; shift 2 ;;
        --days) days="$2"; shift 2 ;;
        --cameras) cameras="$2"; shift 2 ;;
        --service) service="$2"; shift 2 ;;
        --test-intruders) intruders=1; shift ;;
        -h|--help) sed -n '2,29p' "$0"; exit 0 ;;
        *) echo "make-pki.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
[[ -n "$out" ]] || { echo "make-pki.sh: --out DIR is required" >&2; exit 2; }
[[ "$domain" =~ ^[0-9]+$ && "$domain" -le 232 ]] || { echo "make-pki.sh: --domain must be 0..232" >&2; exit 2; }
[[ "$days" =~ ^[0-9]+$ && "$days" -ge 1 ]] || { echo "make-pki.sh: --days must be a whole number >= 1" >&2; exit 2; }
[[ "$deployment" =~ ^[A-Za-z0-9._-]+$ ]] || { echo "make-pki.sh: --deployment: letters, digits, . _ - only" >&2; exit 2; }
command -v openssl >/dev/null || { echo "make-pki.sh: needs openssl (Debian package openssl)" >&2; exit 2; }

umask 077
mkdir -p "$out/ca"
out="$(cd "$out" && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

# Every subject is O=<deployment>, CN=<node>; the permissions grant them by that exact name.
subject() { echo "/O=$deployment/CN=$1"; }
grant_subject() { echo "CN=$1,O=$deployment"; }   # RFC 2253 order, as Access-Permissions compares it

make_ca() {  # name file-stem
    openssl ecparam -name prime256v1 -genkey -noout -out "$out/ca/$2_key.pem"
    openssl req -x509 -new -sha256 -key "$out/ca/$2_key.pem" -subj "$(subject "$1")" -days "$days" \
        -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign,digitalSignature" \
        -out "$out/ca/$2.pem" 2>/dev/null
}

make_identity() {  # node [ca-stem]
    local node="$1" ca="${2:-identity_ca}" dir="$out/$1"
    mkdir -p "$dir"
    openssl ecparam -name prime256v1 -genkey -noout -out "$dir/key.pem"
    openssl req -new -sha256 -key "$dir/key.pem" -subj "$(subject "$node")" -out "$tmp/$node.csr"
    printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature,keyAgreement\n' > "$tmp/$node.ext"
    openssl x509 -req -sha256 -in "$tmp/$node.csr" -CA "$out/ca/$ca.pem" -CAkey "$out/ca/${ca}_key.pem" \
        -set_serial "0x$(openssl rand -hex 8)" -days "$days" -extfile "$tmp/$node.ext" -out "$dir/cert.pem" 2>/dev/null
    chmod 0644 "$dir/cert.pem"
}

sign() {  # xml p7s [ca-stem]: clear-signed S/MIME, which Fast DDS verifies against permissions_ca
    local ca="${3:-permissions_ca}"
    openssl smime -sign -text -in "$1" -out "$2" -signer "$out/ca/$ca.pem" -inkey "$out/ca/${ca}_key.pem"
    chmod 0644 "$1" "$2"
}

topics_xml() {  # topic...
    local t
    echo "          <topics>"
    for t in "$@"; do echo "            <topic>$t</topic>"; done
    echo "          </topics>"
}

# grant node publish-topics subscribe-topics (space-separated lists; "" = none)
grant_xml() {
    local node="$1" pub="$2" sub="$3"
    local not_before not_after
    not_before="$(date -u -d '-1 hour' +%Y-%m-%dT%H:%M:%S)"
    not_after="$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)"
    cat <<XML
    <grant name="$node">
      <subject_name>$(grant_subject "$node")</subject_name>
      <validity><not_before>$not_before</not_before><not_after>$not_after</not_after></validity>
      <allow_rule>
        <domains><id>$domain</id></domains>
XML
    local -a pub_list sub_list
    read -r -a pub_list <<< "$pub"   # word splitting without globbing: a topic may be "*"
    read -r -a sub_list <<< "$sub"
    if [[ -n "$pub" ]]; then echo "        <publish>"; topics_xml "${pub_list[@]}"; echo "        </publish>"; fi
    if [[ -n "$sub" ]]; then echo "        <subscribe>"; topics_xml "${sub_list[@]}"; echo "        </subscribe>"; fi
    cat <<XML
      </allow_rule>
      <default>DENY</default>
    </grant>
XML
}

write_permissions() {  # node publish subscribe [ca-stem]
    local dir="$out/$1"
    {
        echo '<?xml version="1.0" encoding="UTF-8"?>'
        echo '<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">'
        echo '  <permissions>'
        grant_xml "$1" "$2" "$3"
        echo '  </permissions>'
        echo '</dds>'
    } > "$dir/permissions.xml"
    sign "$dir/permissions.xml" "$dir/permissions.p7s" "${4:-permissions_ca}"
    cat > "$dir/security.yaml" <<YAML
# dds.security of node '$1' (deployment $deployment, domain $domain), made by tools/dds-pki/make-pki.sh
security:
  identity_ca: $out/ca/identity_ca.pem
  certificate: $dir/cert.pem
  private_key: $dir/key.pem
  permissions_ca: $out/ca/permissions_ca.pem
  governance: $out/governance.p7s
  permissions: $dir/permissions.p7s
YAML
}

write_governance() {
    cat > "$out/governance.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id>$domain</id></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML
    sign "$out/governance.xml" "$out/governance.p7s"
}

request="rq/${service}Request"
reply="rr/${service}Reply"
camera_topics=""
IFS=',' read -r -a camera_list <<< "$cameras"
for cam in "${camera_list[@]}"; do
    [[ "$cam" =~ ^[A-Za-z0-9_]+$ ]] || { echo "make-pki.sh: --cameras: '$cam' is not a camera name" >&2; exit 2; }
    camera_topics+=" rt/camera/$cam/image/compressed"
done
robot_out="rt/joint_states rt/svla/action_chunk rt/svla/executed_action rt/svla/status $request"
monitor="rt/joint_states rt/svla/action_chunk rt/svla/executed_action rt/svla/status"

make_ca "$deployment identity CA" identity_ca
make_ca "$deployment permissions CA" permissions_ca
write_governance

make_identity robot
write_permissions robot "$robot_out" "$camera_topics rt/svla/estop $reply"
make_identity policy-server
write_permissions policy-server "$reply" "$request"
for cam in "${camera_list[@]}"; do
    make_identity "camera-$cam"
    write_permissions "camera-$cam" "rt/camera/$cam/image/compressed" ""
done
make_identity operator
write_permissions operator "rt/svla/estop" "$monitor"

if [[ $intruders == 1 ]]; then
    make_identity intruder-camera
    write_permissions intruder-camera "" "rt/svla/status"
    make_identity intruder-forged
    make_ca "$deployment rogue CA" rogue_ca
    write_permissions intruder-forged "*" "*" rogue_ca
    # Its own participant trusts the rogue CA (so Fast DDS lets it start: its governance is the
    # deployment's text, re-signed by the rogue CA); the deployment does not.
    cp "$out/governance.xml" "$out/intruder-forged/governance.xml"
    sign "$out/intruder-forged/governance.xml" "$out/intruder-forged/governance.p7s" rogue_ca
    sed -i -e "s|permissions_ca: .*|permissions_ca: $out/ca/rogue_ca.pem|" \
        -e "s|governance: .*|governance: $out/intruder-forged/governance.p7s|" "$out/intruder-forged/security.yaml"
fi

chmod 0644 "$out"/ca/*_ca.pem
echo "make-pki.sh: deployment '$deployment', domain $domain, valid $days days: $out"
