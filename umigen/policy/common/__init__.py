"""Building blocks shared by DP3 and iDP3: UNet, normaliser, EMA, point preprocessing, diffusion."""
