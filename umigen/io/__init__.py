"""Readers and writers of recordings and datasets: session folders, RealSense bags, DP3/DemoGen zarr."""
