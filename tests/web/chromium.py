"""Debian's Chromium as the web tests and the render benchmark launch it (no browser
download can work here): headless, WebGL in software by SwiftShader, no background
traffic."""

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
