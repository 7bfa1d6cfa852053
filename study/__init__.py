"""The paper's study (sections 4.1.4 and 5) simulated on the generated code: `twip paper`."""
