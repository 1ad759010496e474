legs: {left: [
