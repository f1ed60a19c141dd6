function [MF, dA, F_active] = sr_muscle(fmax, alpha, x, xd, x0, q, b)
% SR_MUSCLE  Hill-type fascicle with Bergmark's short-range stiffness (plain model):
%   MF = fmax alpha [1 + q (x - x0)/x0 + b xd/x0],  dA = dMF/dalpha,  F_active = fmax alpha.
% Element-wise (any matching sizes); MF is not clipped (may be negative).
g = 1 + (q * (x - x0) + b * xd) ./ x0;
dA = fmax .* g;
MF = alpha .* dA;
F_active = fmax .* alpha;
end
