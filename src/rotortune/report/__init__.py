"""Reports: one self-contained HTML file of a folder of runs; summaries for the terminal."""
