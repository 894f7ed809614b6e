"""Windows and datasets: flight logs on a uniform grid, cut into network input windows."""
