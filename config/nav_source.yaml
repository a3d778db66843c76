# nav_source options; every key is documented by: build/bin/helimap-nav-source --print-config
source: sim
rate_hz: 100
linger_s: 1.0
