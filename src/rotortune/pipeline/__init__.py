"""What the demo and the folder-writing commands do, as library calls."""
