"""Analysis of runs, pure: bags read into runs, metrics, plots and reports; 'analyse'."""
