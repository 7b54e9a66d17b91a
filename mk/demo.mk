# make demo: one recipe on the default simulated plant, every AGV's firmware in the loop.
demo: setup sil
	$(PIPELESS) run examples/recipes/demo.yaml --report $(BUILD)/demo-report
