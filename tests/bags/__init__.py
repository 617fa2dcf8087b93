"""Tests of ROS bag reading, alignment and latency (a package, so its conftest is its own)."""
