"""Regenerate tests/golden/v1_*.bin — only when deliberately starting a new protocol
version; old golden files must keep decoding."""

from pathlib import Path

from _messages import samples

from cloverleaf.protocol.codec import VERSION, encode

if __name__ == "__main__":
    out = Path(__file__).parent / "golden"
    for name, msg in samples().items():
        (out / f"v{VERSION}_{name}.bin").write_bytes(encode(msg))
