"""What a run gives: exported policies, the mean policy acting, evaluation, video, figures, metrics and loggers."""
