"""mbs-pendulum: physical pendulum chains with dry friction and impacts."""
