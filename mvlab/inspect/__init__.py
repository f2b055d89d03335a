"""Inspection of recordings: conversion to rerun .rrd files for people to look at."""
