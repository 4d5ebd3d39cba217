#!/usr/bin/env bash
# Routes LCM's multicast group to the loopback device, so no LCM packet leaves this machine.
set -eu
group=239.255.76.0/24
if ip route show "$group" 2>/dev/null | grep -q 'dev lo'; then exit 0; fi
if [ "$(id -u)" -ne 0 ]; then
  echo "error: LCM multicast is not routed to lo; run as root: ip route add $group dev lo" >&2
  exit 1
fi
ip link set lo multicast on
ip route replace "$group" dev lo
