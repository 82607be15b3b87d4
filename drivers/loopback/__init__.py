"""A loopback rosbridge server that speaks the real robot PC's protocol (tests, dry runs)."""
